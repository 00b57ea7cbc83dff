# The CPU-sized front end: a small Llama trained from scratch on Multi-GraspSet-mini.
#   python -m llm_frontend.train --config configs/graspllm_tiny.yaml
# Resumable (run the same command again). Keys: llm_frontend.train.TrainConfig.
dataset: data/multigraspset_mini
out: runs/graspllm-tiny
lm: tiny                 # or a local Hugging Face causal-LM folder (Vicuna, Qwen, ...): lm: /models/vicuna-7b
tiny: {hidden_size: 128, num_layers: 4, num_heads: 4, intermediate_size: 384, vocab_size: 4096}
encoder: {num_groups: 32, group_size: 32, width: 128, depth: 2, heads: 4}
position_frame: object   # tiny-mini bins the wrist position in metres (codec.json version 1)
num_points: 1024         # per object; the seed paper uses 8,192
batch_size: 16
max_length: 320
stages:
  - {name: align, epochs: 1, learning_rate: 1.0e-3, types: [single_round]}   # encoder, adaptor, token rows
  - {name: instruct, epochs: 2, learning_rate: 5.0e-4}                       # everything, all conversation types
seed: 0
checkpoint_every: 250
