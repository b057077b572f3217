# Scheduled dataset sweeps. Needs a real server: `prefect server start`, then from the repo root
#   PREFECT_API_URL=http://127.0.0.1:4200/api prefect deploy --prefect-file deployments/prefect.yaml --all
#   prefect worker start --pool aeroplace-local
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
