envmap_add_program(bake)
