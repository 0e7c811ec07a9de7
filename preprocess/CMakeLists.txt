# psa_preprocess: ground segmentation, clustering, cluster filters and box fitting.
file(GLOB_RECURSE PSA_PREPROCESS_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(psa_preprocess STATIC ${PSA_PREPROCESS_SOURCES})
target_include_directories(psa_preprocess PUBLIC include)
target_link_libraries(psa_preprocess PUBLIC psa_common psa_data Eigen3::Eigen nlohmann_json::nlohmann_json)

add_subdirectory(tools)
add_subdirectory(bench)
