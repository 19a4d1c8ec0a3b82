# cor_add_test(NAME SOURCES src... LIBS lib...): one GoogleTest executable registered with CTest.
# Tests run from the source tree's root so that data_samples/ and ../shared resolve the same way
# as in the README's commands.
function(cor_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  target_compile_definitions(${name} PRIVATE
    COR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    COR_BINARY_DIR="${PROJECT_BINARY_DIR}"
    COR_EXE="$<TARGET_FILE:cor>")
  include(GoogleTest)
  gtest_discover_tests(${name} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 600)
endfunction()
