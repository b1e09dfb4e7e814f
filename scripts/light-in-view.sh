# The light-in-view step every SAM-like network of the scripts takes after
# its first (README, "Why SAM stands at junctions"): the paper's 10 h
# collected again with the expert waiting where its own light is in the
# camera's view, and STOP_LV steps on it from the first step's weights, in
# fp32, as the shipped pair was trained. Sourced by scripts/reproduce,
# scripts/compare and scripts/ablate, so the three train the same way.
LV="--light-setback 13"
STOP_LV=${STOP_LV:-9000}
TRAIN_LV="--profile cpu --precision fp32 --data data/train-s13 --val data/val-s13 --val-every 3000"
