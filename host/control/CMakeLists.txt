# selftouch::host_control — composite tactile servoing (paper Eqs. 2–5), the task state machine and
# safety, palm trajectories. Arm kinematics and IK are host/robot's. Pure computation on Eigen
# fixed-size types; never sees a socket.
add_library(selftouch_host_control STATIC
  src/servo.cpp src/trajectory.cpp src/controller.cpp)
add_library(selftouch::host_control ALIAS selftouch_host_control)
target_include_directories(selftouch_host_control PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(selftouch_host_control PUBLIC selftouch::host_robot selftouch::host_base Eigen3::Eigen)
# The control step must not allocate: tests arm Eigen's run-time malloc check.
target_compile_definitions(selftouch_host_control PUBLIC EIGEN_RUNTIME_NO_MALLOC)
# Eigen at -O0 is ~50x slower; keep the (ASan) debug build usable for the closed-loop tests.
target_compile_options(selftouch_host_control PRIVATE $<$<CONFIG:Debug>:-O1>)
selftouch_project_target(selftouch_host_control)
