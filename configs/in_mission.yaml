# The in-mission protocol's dataset (#18): runs long enough that most samples have a metre or
# more of driving on their wall behind them, so what the robot has felt can inform what it
# predicts. Train on it, then evaluate on held-out seeds of its test split:
#   travmap dataset configs/in_mission.yaml --out in_mission.parquet
#   travmap train configs/in_mission.yaml --data in_mission.parquet --out in_mission.skops
#   travmap evaluate in_mission.skops --data in_mission.parquet
# (or `tools/reproduce_paper.py --config configs/in_mission.yaml --seeds 0,1,2`).

dataset:
  splits:
    train:
      family: normed
      runs: 12
    train_extra:
      family: realistic
      runs: 12
    test:
      family: realistic
      runs: 40
  wall_size_m: [1.6, 4.0]
  path_length_m: 3.0
  samples_per_run: 40
