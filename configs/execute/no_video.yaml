# A sweep without the chase videos: the flights, their verdicts and their MCAP records are the same, and a
# MuJoCo flight runs about six times faster on a CPU without rendering (aeroplace bench perf). Use:
#   aeroplace sweep DATASET --summary S.json --execute sim --config configs/execute/no_video.yaml
execute:
  flight:
    video: false
