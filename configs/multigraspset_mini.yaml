# Multi-GraspSet-mini: the dataset that ships with the repository (data/multigraspset_mini).
#   python -m graspopt.synthesize --config configs/multigraspset_mini.yaml --workers 2
# Resumable: run it again to continue. Then: python -m graspopt.dataset build --config configs/multigraspset_mini.yaml
# Batch seeds depend only on (seed, hand, object, batch), so raising num or max_batches extends a
# build: the grasps already kept stay first and unchanged.
hand: all
object:
  categories: all      # every category of the procedural library (20)
  seeds: 5             # instances 0..4 of each: 100 objects
num: 20                # verified grasps per (hand, object)
seed: 0
attempts_per_batch: 8
max_batches: 8         # give up on a (hand, object) after 64 attempts
per_hand:
  panda:               # the parallel gripper's yield is ~8%: try longer
    max_batches: 10
protocol: lift
# The program that built the shipped dataset (graspopt.synthesize.LEGACY_PROGRAM), pinned so this
# file rebuilds it grasp for grasp; the command's defaults have moved on (docs/benchmarks.md,
# "Synthesis defaults").
starts: surface
program: {quality: none}
screen: {candidates: 1}
min_epsilon: null      # no epsilon test: the QP residual alone decided
out: data/multigraspset_mini/build
