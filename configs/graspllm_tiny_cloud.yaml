# tiny-mini's size and budget, with the wrist position in the cloud's frame, partial-view
# augmentation and a point encoder pre-trained on the procedural library:
#   python -m llm_frontend.pretrain --out models/encoders/parts-32x128.safetensors --threads 1 --steps 500
#   python -m llm_frontend.train --config configs/graspllm_tiny_cloud.yaml --threads 1
# Resumable (run the same command again). Keys: llm_frontend.train.TrainConfig.
dataset: data/multigraspset_mini
out: runs/graspllm-tiny-cloud
lm: tiny
tiny: {hidden_size: 128, num_layers: 4, num_heads: 4, intermediate_size: 384, vocab_size: 4096}
encoder: {num_groups: 32, group_size: 32, width: 128, depth: 2, heads: 4}
encoder_init: models/encoders/parts-32x128.safetensors
encoder_lr_scale: 0.1            # the pre-trained encoder learns at a tenth of each stage's rate (0 freezes it)
position_frame: cloud            # wrist position binned in cloud radii, in the frame the encoder sees
partial_view_probability: 0.3    # a training example is shown on a single-view partial cloud 30 % of the time
partial_views: 4                 # seeded viewpoints per object
num_points: 1024
batch_size: 16
max_length: 320
# A quarter of tiny-mini's steps (240 + 990 instead of 961 + 3,962): on the shared machine a step took
# 1.5 s (tiny-mini had 0.55 s), so this is what fits in about 45 minutes of one thread there.
stages:
  - {name: align, epochs: 0.25, learning_rate: 1.0e-3, types: [single_round]}
  - {name: instruct, epochs: 0.5, learning_rate: 5.0e-4}
seed: 0
checkpoint_every: 250
