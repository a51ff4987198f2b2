# A lab program that uses the *installed* gimbal-imucal (find_package), as a user's would.
cmake_minimum_required(VERSION 3.25)
project(gimbalcal_consumer LANGUAGES CXX)
find_package(GimbalCal 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE GimbalCal::imucal GimbalCal::gimbal)
