# Multi-GraspSet at the seed paper's scale: 2,100 objects, 5 hands, about 140k verified grasps.
# Run on a Ray cluster:
#   python -m graspopt.synthesize --config configs/multigraspset_full.yaml --backend ray --address auto
# Cost estimate from measured throughput: docs/dataset.md.
hand: all
object:
  categories: all
  seeds: 105           # 20 categories x 105 instances = 2,100 objects
num: 14                # 2,100 x 5 x 14 = 147,000 grasps at most
seed: 0
attempts_per_batch: 8
max_batches: 6
protocol: lift
out: data/multigraspset_full/build
