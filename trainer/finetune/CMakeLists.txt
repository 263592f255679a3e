# RL fine-tuning: DPPO and DIA (issue 5). The estimators and the PPO math are plain
# functions (dia_finetune_math, no dependency beyond the runtime headers) so their tests
# build on their own; dia_finetune adds the trainer loop, evaluation and checkpoints.
add_library(dia_finetune_math STATIC
  advantages.cpp
  logprob.cpp
  ppo_math.cpp
  reward_scaler.cpp
)
target_include_directories(dia_finetune_math PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dia_finetune_math PUBLIC dia_runtime PRIVATE dia_warnings)

if(TARGET dia_trainer AND TARGET dia_models)
  add_library(dia_finetune STATIC
    finetune_config.cpp
    critics.cpp
    evaluate.cpp
    run_dir.cpp
    ppo_update.cpp
    chunk_pool.h
    episode_success.h
    q_update.cpp
    q_update_td.cpp
    finetune_authors.cpp
    gradient_diagnostics.cpp
    vk_update.cpp
    probe.cpp
    metrics.cpp
    trainer_state.cpp
    finetune.cpp
    finetune_rollout.cpp
    finetune_state.cpp
    finetune_api.cpp
    plots.cpp
    run_finetune.cpp
  )
  target_link_libraries(dia_finetune PUBLIC dia_finetune_math dia_trainer dia_models PRIVATE dia_warnings)
endif()
