# Multi-GraspSet-mini: the dataset that ships with the repository (data/multigraspset_mini).
#   python -m graspopt.synthesize --config configs/multigraspset_mini.yaml --workers 2
# Resumable: run it again to continue. Then: python -m graspopt.dataset build --config configs/multigraspset_mini.yaml
hand: all
object:
  categories: all      # every category of the procedural library (20)
  seeds: 5             # instances 0..4 of each: 100 objects
num: 10                # verified grasps per (hand, object)
seed: 0
attempts_per_batch: 8
max_batches: 4         # give up on a (hand, object) after 32 attempts
protocol: lift
out: data/multigraspset_mini/build
