# The embedded default profile: honest and small enough for a 2-core CPU.
# The paper's sizes are in params/paper.yaml (see README, "Profiles").
base:
  seed: 0
  threads: 2
  categories: [mug, bowl, bottle]
