# Your own data in the layout of docs/FORMAT.md: ipr-exp dataset=custom dataset.root=/path/to/data
# The simulate stage then only validates (ingests) the sequences.
name: custom
format: sim
# what reads a split: (root, patterns, split) -> sequences; point it at your own to read
# another layout without touching the pipeline
loader:
  _target_: ipr_exp.data.session_scan.load_sim_split
  _partial_: true
root: ???
generate: false
train: [train/*]
id_test: [test/*]
ood_test: [ood/*]
