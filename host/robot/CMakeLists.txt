# selftouch::host_robot — LWR 4+ kinematics (FK, geometric Jacobian, adjoints, DLS resolved-rate
# IK) and the simulated joint-impedance arm. Immutable ArmModel + preallocated ArmData; fixed-size
# Eigen only; nothing in the per-tick functions allocates (tests/robot proves it under Eigen's
# malloc check, which is why EIGEN_RUNTIME_NO_MALLOC is public: every user compiles the same
# Eigen allocation functions, so the check is meaningful and ODR-consistent).
add_library(selftouch_host_robot STATIC
  src/spatial.cpp
  src/arm_model.cpp
  src/kinematics.cpp
  src/ik.cpp
  src/impedance_arm.cpp)
add_library(selftouch::host_robot ALIAS selftouch_host_robot)
target_include_directories(selftouch_host_robot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(selftouch_host_robot PUBLIC selftouch::host_base Eigen3::Eigen)
target_compile_definitions(selftouch_host_robot PUBLIC EIGEN_RUNTIME_NO_MALLOC)
selftouch_project_target(selftouch_host_robot)
