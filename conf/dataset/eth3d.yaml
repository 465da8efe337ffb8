# ETH3D two-view stereo: ipr-exp experiment=stereo_accuracy dataset=eth3d dataset.root=DIR
# DIR holds scene folders (im0.png, im1.png, calib.txt, and disp0GT.pfm from the ground-truth
# archive unpacked into the same folders) or is one. Scenes without disp0GT.pfm (the test
# set) have no ground truth to measure against.
name: eth3d
format: eth3d
root: ???
generate: false
train: []
id_test: ["*"]
ood_test: []
