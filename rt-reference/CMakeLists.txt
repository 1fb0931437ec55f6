envmap_add_program(rt-reference)

# bench --peer cycles runs cycles_scene.py in Blender: the script is compiled into the program
# (written out at run time), so the bench works wherever the program is, without the sources.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cycles_scene.py)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/cycles_scene.py ENVMAP_CYCLES_SCRIPT)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/generated/cycles_script.h
  CONTENT "#pragma once\n// Generated from rt-reference/cycles_scene.py by rt-reference/CMakeLists.txt.\nnamespace envmap {\ninline const char* const kCyclesScript = R\"PYSCRIPT(@ENVMAP_CYCLES_SCRIPT@)PYSCRIPT\";\n}\n"
  @ONLY)
target_include_directories(rt_reference_stages PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

# The path tracer's inner loop calls from one stage file into another (integrator -> lights, bsdf)
# for every ray and every sample: link-time optimisation inlines those calls. Measured on the
# liver scene's bench, alternated: pt_to_embree_ratio 0.77-0.79 -> 0.82-0.83, the images bit for
# bit the same (on the default x86-64 target, which has no FMA to contract across the inlined
# calls). The program and its tests link the stages' slim LTO objects, so both take it: any other
# target that links rt_reference_stages must take it too, or its link fails.
include(CheckIPOSupported)
check_ipo_supported(RESULT ENVMAP_RT_IPO LANGUAGES CXX)
if(ENVMAP_RT_IPO)
  set_property(TARGET rt_reference_stages rt-reference PROPERTY INTERPROCEDURAL_OPTIMIZATION_RELEASE TRUE)
  if(TARGET rt_reference_tests)
    set_property(TARGET rt_reference_tests PROPERTY INTERPROCEDURAL_OPTIMIZATION_RELEASE TRUE)
  endif()
endif()
