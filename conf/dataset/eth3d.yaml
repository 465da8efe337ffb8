# ETH3D two-view stereo: ipr-exp experiment=stereo_accuracy dataset=eth3d dataset.root=DIR
# DIR holds scene folders (im0.png, im1.png, calib.txt, and disp0GT.pfm from the ground-truth
# archive unpacked into the same folders) or is one. Scenes without disp0GT.pfm (the test
# set) have no ground truth to measure against.
name: eth3d
format: eth3d
# what reads a split: (root, patterns, split) -> sequences; point it at your own to read
# another layout without touching the pipeline
loader:
  _target_: ipr_exp.data.middlebury.load_eth3d_split
  _partial_: true
root: ???
generate: false
train: []
id_test: ["*"]
ood_test: []
