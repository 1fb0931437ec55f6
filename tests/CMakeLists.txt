# End-to-end tests: they run the programs in build/bin.
file(GLOB E2E_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
envmap_add_tests(e2e_tests SOURCES ${E2E_TESTS} LIBS envmap_core LABELS e2e)
envmap_add_tests(study_tests SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/study_check.cpp LABELS study slow)
