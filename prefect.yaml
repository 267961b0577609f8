# The deployments for a process work pool (the compose stack's worker, or any machine with the
# project installed): `prefect work-pool create ballast-process --type process` once, then
# `prefect deploy --all` from the project folder. The same deployments as `ballast serve`
# (flows/serve.py); tests/flows/test_flows.py::test_served_deployments_are_the_ones_prefect_yaml_registers
# keeps the two in step.
name: ballast
prefect-version: 3.9.4

pull:
  - prefect.deployments.steps.set_working_directory:
      directory: /app

definitions:
  work_pool: &pool
    name: ballast-process
    work_queue_name: default

deployments:
  - name: ballast
    entrypoint: flows/stage_flows.py:ingest_campaign
    work_pool: *pool
  - name: ballast
    entrypoint: flows/stage_flows.py:identify_modes
    work_pool: *pool
  - name: ballast
    entrypoint: flows/stage_flows.py:update_beam
    work_pool: *pool
  - name: ballast
    entrypoint: flows/stage_flows.py:process_passage
    work_pool: *pool
  - name: ballast
    entrypoint: flows/campaign.py:process_campaign
    work_pool: *pool
  - name: watch
    entrypoint: flows/campaign.py:process_campaign
    parameters:
      campaign_dir: /data/campaigns
    schedules:
      - cron: "*/30 * * * *"
    work_pool: *pool
  - name: ballast
    entrypoint: flows/stage_flows.py:maintain_store
    schedules:
      - cron: "0 3 * * 0"
    work_pool: *pool
