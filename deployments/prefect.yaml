# Scheduled dataset sweeps on a real server (README, "Scheduled sweeps on a Prefect server"). From the repo root:
#   prefect server start &                     # UI and API at http://127.0.0.1:4200
#   export PREFECT_API_URL=http://127.0.0.1:4200/api
#   prefect work-pool create aeroplace-local --type process
#   AEROPLACE_ROOT=$PWD prefect deploy --prefect-file deployments/prefect.yaml --all
#   prefect worker start --pool aeroplace-local
# AEROPLACE_ROOT (the checkout the worker runs the flow from) is read when deploying: the pull step below
# stores it as an absolute path. Relative parameters are relative to it; override any at run time with
#   prefect deployment run 'aeroplace-sweep-dataset/nightly-benchmark' --param dataset_dir=... --param until=...
# tests/flows/test_deploy_server.py deploys this file to a server started for the test.
name: aeroplace-flow
prefect-version: 3.9.0

pull:
  - prefect.deployments.steps.set_working_directory:
      directory: "{{ $AEROPLACE_ROOT }}"

deployments:
  - name: nightly-benchmark
    description: Sweep the seed-0 realistic benchmark every night; failed tasks are rerun first thing.
    entrypoint: flows/sweep.py:sweep_dataset
    parameters:
      dataset_dir: bench/seed0_realistic
      summary: reports/nightly_summary.json
      runs: runs/nightly
      workers: 2
    schedules:
      - cron: "0 2 * * *"
        timezone: UTC
    work_pool:
      name: aeroplace-local
      job_variables:
        env:
          MUJOCO_GL: egl  # the execute stage renders offscreen; a worker has no display
  - name: retry-failed
    description: Rerun only the tasks whose last nightly run failed (transient API or link errors).
    entrypoint: flows/sweep.py:sweep_dataset
    parameters:
      dataset_dir: bench/seed0_realistic
      summary: reports/nightly_summary.json
      runs: runs/nightly
      workers: 2
      retry_failed: true
    schedules:
      - cron: "0 6 * * *"
        timezone: UTC
    work_pool:
      name: aeroplace-local
      job_variables:
        env:
          MUJOCO_GL: egl  # the execute stage renders offscreen; a worker has no display
