# Benchmark programs: they print their figures; they are not tests.
foreach(d tracker fitting dem cfd lammps)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${d}/CMakeLists.txt AND NOT d IN_LIST COR_SKIP_MODULES)
    add_subdirectory(${d})
  endif()
endforeach()
