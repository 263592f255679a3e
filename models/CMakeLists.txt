# MuJoCo tasks, one folder per task, and the environment interface (env.h). Depends on
# MuJoCo and the standard library only: the trainer depends on models, never the reverse.

# Debian 12's mujocoTargets.cmake lists /usr/include/libqhull_r/ among the include
# directories although nothing of MuJoCo's public headers needs it and libqhull-dev is not
# a dependency; CMake refuses a non-existent path. Keep only the paths that exist.
get_target_property(_dia_mj_inc mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
set(_dia_mj_inc_ok "")
foreach(_d IN LISTS _dia_mj_inc)
  if(EXISTS "${_d}")
    list(APPEND _dia_mj_inc_ok "${_d}")
  endif()
endforeach()
set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_dia_mj_inc_ok}")

# Embeds an MJCF file under models/ as a string constant (see embed_text.cmake).
function(dia_embed_xml out_var rel symbol)
  set(in ${CMAKE_CURRENT_SOURCE_DIR}/${rel})
  string(REPLACE "/" "_" stem ${rel})
  string(REPLACE ".xml" "" stem ${stem})
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${stem}_xml.cpp)
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${in} -DOUT=${out} -DSYMBOL=${symbol}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake
    DEPENDS ${in} ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake
    COMMENT "Embedding ${rel}")
  set(${out_var} ${out} PARENT_SCOPE)
endfunction()

# Embeds models/<task>/scene.xml.
function(dia_embed_scene out_var task symbol)
  dia_embed_xml(out ${task}/scene.xml ${symbol})
  set(${out_var} ${out} PARENT_SCOPE)
endfunction()

dia_embed_scene(avoid_xml avoid kAvoidSceneXml)
dia_embed_scene(lift_xml lift kLiftSceneXml)
dia_embed_scene(kitchen_xml kitchen kKitchenSceneXml)
dia_embed_xml(kitchen_arm_xml kitchen/arm_scene.xml kKitchenArmSceneXml)
dia_embed_xml(panda_xml arms/panda.xml kPandaXml)
dia_embed_xml(panda_bare_xml arms/bare_scene.xml kPandaBareSceneXml)

add_library(dia_models STATIC
  env.h env.cpp
  mujoco_util.h mujoco_util.cpp
  state_io.h state_io.cpp
  demos.h rng.h
  avoid/avoid_env.h avoid/avoid_env.cpp
  avoid/avoid_demos.h avoid/avoid_demos.cpp
  avoid/avoid_tracking.h avoid/avoid_tracking.cpp
  lift/lift_env.h lift/lift_env.cpp
  lift/lift_demos.h lift/lift_demos.cpp
  kitchen/kitchen_env.h kitchen/kitchen_env.cpp
  kitchen/kitchen_demos.h kitchen/kitchen_demos.cpp
  kitchen/kitchen_arm_env.h kitchen/kitchen_arm_env.cpp
  kitchen/kitchen_arm_demos.h kitchen/kitchen_arm_demos.cpp
  arms/panda_spec.h arms/panda_spec.cpp
  arms/panda_arm.h arms/panda_arm.cpp
  arms/dense.h arms/dense.cpp
  arms/joint_velocity_control.h arms/joint_velocity_control.cpp
  arms/osc_control.h arms/osc_control.cpp
  arms/dls_ik.h arms/dls_ik.cpp
  ${avoid_xml} ${lift_xml} ${kitchen_xml} ${kitchen_arm_xml} ${panda_xml} ${panda_bare_xml}
)
target_include_directories(dia_models PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dia_models PUBLIC mujoco::mujoco Threads::Threads PRIVATE dia_warnings)

# Fits the Avoid tracking plant to D3IL's statistics (models/README.md); not run by tests.
add_executable(dia_avoid_plant_fit avoid/plant_fit_main.cpp)
target_link_libraries(dia_avoid_plant_fit PRIVATE dia_models dia_warnings)
