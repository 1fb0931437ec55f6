envmap_add_program(rt-reference)

# bench --peer cycles runs cycles_scene.py in Blender: the script is compiled into the program
# (written out at run time), so the bench works wherever the program is, without the sources.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cycles_scene.py)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/cycles_scene.py ENVMAP_CYCLES_SCRIPT)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/generated/cycles_script.h
  CONTENT "#pragma once\n// Generated from rt-reference/cycles_scene.py by rt-reference/CMakeLists.txt.\nnamespace envmap {\ninline const char* const kCyclesScript = R\"PYSCRIPT(@ENVMAP_CYCLES_SCRIPT@)PYSCRIPT\";\n}\n"
  @ONLY)
target_include_directories(rt_reference_stages PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
