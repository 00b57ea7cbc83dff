# tiny-mini's recipe (sizes, frame, schedule) with one change: the position bins place each hand's
# grasp centre (its mean contact centroid in the hand frame) instead of its wrist origin.
#   python -m llm_frontend.train --config configs/graspllm_tiny_centre.yaml --threads 1
# Resumable (run the same command again). Keys: llm_frontend.train.TrainConfig.
dataset: data/multigraspset_mini
out: runs/graspllm-tiny-centre
lm: tiny
tiny: {hidden_size: 128, num_layers: 4, num_heads: 4, intermediate_size: 384, vocab_size: 4096}
encoder: {num_groups: 32, group_size: 32, width: 128, depth: 2, heads: 4}
position_frame: object   # metres in the object frame, as tiny-mini
position_anchor: grasp_centre
num_points: 1024
batch_size: 16
max_length: 320
stages:
  - {name: align, epochs: 1, learning_rate: 1.0e-3, types: [single_round]}
  - {name: instruct, epochs: 2, learning_rate: 5.0e-4}
seed: 0
checkpoint_every: 250
