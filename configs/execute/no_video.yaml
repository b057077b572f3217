# Flights without the chase camera: the flights, their verdicts and their MCAP records are the same, and a
# MuJoCo flight runs several times faster on a CPU without rendering (aeroplace bench perf). Use:
#   aeroplace run TASK --execute sim --config configs/execute/no_video.yaml
# (a sweep takes --videos none; by default it renders each flight's keyframes only).
execute:
  flight:
    video: none
