# fitting: the restitution law (materials, coefficient table, e(v, E*, T), Thornton) and its fit with
# Ceres Solver, with the exporters (JSON, CSV, HDF5, plots).
find_package(Ceres REQUIRED)
# FindHDF5 probes its C wrapper with a C compile, so the C language must be on.
enable_language(C)
find_package(HDF5 REQUIRED COMPONENTS C)

# The bundled material database, compiled in so that an installed `cor` needs no source tree.
set(materials_csv ${PROJECT_SOURCE_DIR}/data_samples/fitting/materials.csv)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${materials_csv})
file(READ ${materials_csv} COR_MATERIALS_CSV)
configure_file(src/bundled_materials.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/bundled_materials.cpp @ONLY)

file(GLOB fitting_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(fitting ${fitting_sources} ${CMAKE_CURRENT_BINARY_DIR}/bundled_materials.cpp)
target_include_directories(fitting PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fitting PUBLIC cor_common PRIVATE Ceres::ceres ${HDF5_C_LIBRARIES} Threads::Threads)
target_include_directories(fitting PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(fitting PRIVATE ${HDF5_C_DEFINITIONS})
