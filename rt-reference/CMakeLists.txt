envmap_add_program(rt-reference)
