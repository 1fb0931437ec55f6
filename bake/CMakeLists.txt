envmap_add_program(bake LIBS Eigen3::Eigen)
