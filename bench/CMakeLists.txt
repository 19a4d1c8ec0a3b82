# Benchmark programs: they print their figures; they are not tests.
foreach(d tracker fitting dem cfd)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${d}/CMakeLists.txt)
    add_subdirectory(${d})
  endif()
endforeach()
