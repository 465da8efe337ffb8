# Real KITTI odometry: ipr-exp dataset=kitti dataset.root=/path/to/kitti/dataset
# (root/sequences/NN/{image_2,image_3,calib.txt,times.txt}, root/poses/NN.txt).
name: kitti
format: kitti
# what reads a split: (root, patterns, split) -> sequences; point it at your own to read
# another layout without touching the pipeline
loader:
  _target_: ipr_exp.data.kitti.load_kitti_split
  _partial_: true
root: ???
generate: false
train: ["00", "01", "02"]
id_test: ["05"]
ood_test: []
