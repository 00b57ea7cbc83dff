# As graspllm_tiny_centre.yaml, with the point encoder pre-trained on the procedural library
# (models/encoders/parts-32x128.safetensors) learning at a tenth of the rate.
#   python -m llm_frontend.train --config configs/graspllm_tiny_centre_pre.yaml --threads 1
# Resumable (run the same command again). Keys: llm_frontend.train.TrainConfig.
dataset: data/multigraspset_mini
out: runs/graspllm-tiny-centre-pre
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
encoder_init: models/encoders/parts-32x128.safetensors
encoder_lr_scale: 0.1
