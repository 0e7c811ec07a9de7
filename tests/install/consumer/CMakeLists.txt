# A project outside the psa-ssl tree that uses the installed package, as a downstream user would.
cmake_minimum_required(VERSION 3.18)
project(psa_ssl_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(psa-ssl 0.1 REQUIRED)

add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE psa::preprocess psa::data)

if(TARGET psa::trainer)
  add_executable(consumer_trainer consumer_trainer.cpp)
  target_link_libraries(consumer_trainer PRIVATE psa::trainer)
endif()
