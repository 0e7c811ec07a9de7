# psa_trainer: the sparse-convolution engine (coordinates, kernel maps, operators with autograd) and MinkUNet on
# libtorch. It links libtorch, psa_common, psa_data and psa_augment (none of which uses PCL, CGAL or OpenCV), so the
# same sources build against a CUDA libtorch. Torch headers are expensive (6-20 s per TU), so most TUs include single ATen operator headers and
# only the autograd/module TUs pull in the heavy ones.
add_library(psa_trainer STATIC
  src/archive_format.cpp
  src/checkpoint.cpp
  src/collectives.cpp
  src/coordinate_hash.cpp
  src/coordinate_index.cpp
  src/coordinate_key.cpp
  src/coordinate_manager.cpp
  src/data/frame_scene.cpp
  src/data/pretrain_collate.cpp
  src/data/pretrain_data_params.cpp
  src/data/pretrain_dataset.cpp
  src/data/pretrain_loader.cpp
  src/det/center_head.cpp
  src/det/detect_run.cpp
  src/det/detect_train.cpp
  src/det/detection_model.cpp
  src/det/detection_sample.cpp
  src/det/gt_sampling.cpp
  src/det/kitti_ap.cpp
  src/distributed/data_parallel.cpp
  src/distributed/distributed_options.cpp
  src/distributed/gradient_all_reducer.cpp
  src/distributed/module_broadcast.cpp
  src/distributed/process_group_collectives.cpp
  src/distributed/sync_batch_norm.cpp
  src/hashed_dropout.cpp
  src/interop/backbone_export.cpp
  src/interop/minkunet_layout.cpp
  src/interop/python_checkpoint.cpp
  src/interop/torch_save.cpp
  src/kernel_map.cpp
  src/kernel_map_hash.cpp
  src/kernel_map_sorted.cpp
  src/kernels/row_gemm.cpp
  src/layers.cpp
  src/minkunet.cpp
  src/pooling.cpp
  src/row_linear.cpp
  src/runtime.cpp
  src/seg/confusion_matrix.cpp
  src/seg/finetune.cpp
  src/seg/finetune_config.cpp
  src/seg/finetune_run.cpp
  src/seg/label_split.cpp
  src/seg/linear_probe.cpp
  src/seg/predict.cpp
  src/seg/probe_run.cpp
  src/seg/seg_eval_run.cpp
  src/seg/seg_data.cpp
  src/seg/seg_loss.cpp
  src/seg/seg_model.cpp
  src/sparse_conv.cpp
  src/sparse_features.cpp
  src/sparse_tensor.cpp
  src/ssl/box_coder.cpp
  src/ssl/box_head.cpp
  src/ssl/delta_heads.cpp
  src/ssl/ema.cpp
  src/ssl/embedding_spread.cpp
  src/ssl/losses.cpp
  src/ssl/moco_queue.cpp
  src/ssl/pretrain_model.cpp
  src/ssl/pretrain_model_config.cpp
  src/ssl/projection_head.cpp
  src/ssl/synced_batch_norm.cpp
  src/train/epoch_order.cpp
  src/train/gradient_clipping.cpp
  src/train/jsonl_log.cpp
  src/train/lr_schedule.cpp
  src/train/pretrain_config.cpp
  src/train/pretrain_loop.cpp
  src/train/run_directory.cpp
  src/train/sgd.cpp
  src/train/training_state.cpp
  src/voxelize.cpp
)
psa_public_headers(psa_trainer ${CMAKE_CURRENT_SOURCE_DIR}/include)
psa_install_libraries(psa_trainer)
# psa_data (frame readers) and psa_augment (views) carry no PCL/CGAL/OpenCV either, so the trainer stays buildable
# against a CUDA libtorch with only Eigen, yaml-cpp and nlohmann-json besides.
target_link_libraries(psa_trainer PUBLIC psa_common psa_data psa_augment torch)
# at::parallel_for is a header template whose OpenMP body is only compiled in when _OPENMP is defined: without
# -fopenmp every parallel loop of ours (convolution tasks, kernel-map lookups, pooling) silently ran on one
# thread, while libtorch's own operators used both cores. libtorch links libgomp, so this is the same runtime.
find_package(OpenMP REQUIRED COMPONENTS CXX)
target_link_libraries(psa_trainer PUBLIC OpenMP::OpenMP_CXX)

# Benchmarks are plain programs printing numbers; they never run as tests.
add_executable(bench_sparse_conv bench/bench_sparse_conv.cpp)
target_link_libraries(bench_sparse_conv PRIVATE psa_trainer)
# Steps/s for 1..N forked local ranks (docs/distributed.md).
add_executable(bench_data_parallel bench/bench_data_parallel.cpp)
target_link_libraries(bench_data_parallel PRIVATE psa_trainer nlohmann_json::nlohmann_json)

# Tool main()s and their benchmarks, one .cmake fragment per area.
foreach(fragment pretrain finetune detect distributed interop)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tools/${fragment}.cmake)
endforeach()
