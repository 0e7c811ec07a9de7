# OpenCV core/imgproc/imgcodecs as the imported target psa::opencv.
# Debian ships OpenCVConfig.cmake only in the big libopencv-dev meta package (which drags in VTK, Qt and every
# module); the per-module -dev packages we install have headers and libraries but no CMake config, so fall
# back to finding those directly.
find_package(OpenCV 4 QUIET CONFIG COMPONENTS core imgproc imgcodecs)
add_library(psa::opencv INTERFACE IMPORTED)
if(OpenCV_FOUND)
  target_link_libraries(psa::opencv INTERFACE opencv_core opencv_imgproc opencv_imgcodecs)
else()
  find_path(PSA_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  foreach(m core imgproc imgcodecs)
    find_library(PSA_OPENCV_${m} NAMES opencv_${m} REQUIRED)
    target_link_libraries(psa::opencv INTERFACE ${PSA_OPENCV_${m}})
  endforeach()
  target_include_directories(psa::opencv SYSTEM INTERFACE ${PSA_OPENCV_INCLUDE_DIR})
  message(STATUS "OpenCV (core, imgproc, imgcodecs): ${PSA_OPENCV_INCLUDE_DIR}")
endif()
