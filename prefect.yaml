# The deployments for a process work pool (the compose stack's worker, flows/local_stack.py, or
# any machine with the project installed): `prefect work-pool create ballast-process --type
# process` once, then `prefect deploy --all` from the project folder. The same deployments as
# `ballast serve` (flows/serve.py); tests/flows/test_flows.py::test_served_deployments_are_the_ones_prefect_yaml_registers
# keeps the two in step.
#
# No pull section: Prefect's default pull step is `set_working_directory` to the folder
# `prefect deploy` ran in (/app in the image, the checkout elsewhere), so the worker finds the
# entrypoints wherever the project is. The watched folder of `process-campaign/watch` is
# $BALLAST_CAMPAIGNS when `prefect deploy` runs (compose: /data/campaigns). Entrypoints are
# module paths (`flows.campaign:...`, not `flows/campaign.py:...`): a flow loaded from a file
# path gets a module name no other process can import, and the Dask task runner pickles the
# flow by reference, so its scheduler and workers must import it as `flows.campaign`.
name: ballast
prefect-version: 3.9.4

definitions:
  work_pool: &pool
    name: ballast-process
    work_queue_name: default

deployments:
  - name: ballast
    entrypoint: flows.stage_flows:ingest_campaign
    work_pool: *pool
  - name: ballast
    entrypoint: flows.stage_flows:identify_modes
    work_pool: *pool
  - name: ballast
    entrypoint: flows.stage_flows:update_beam
    work_pool: *pool
  - name: ballast
    entrypoint: flows.stage_flows:process_passage
    work_pool: *pool
  - name: ballast
    entrypoint: flows.campaign:process_campaign
    work_pool: *pool
  - name: watch
    entrypoint: flows.campaign:process_campaign
    parameters:
      campaign_dir: "{{ $BALLAST_CAMPAIGNS }}"
    schedules:
      - cron: "*/30 * * * *"
    work_pool: *pool
  - name: ballast
    entrypoint: flows.stage_flows:maintain_store
    schedules:
      - cron: "0 3 * * 0"
    work_pool: *pool
  # after each completed process-campaign run (flows/monitor.py TRIGGER, kept in step with it
  # by tests/flows/test_monitor_deployment.py)
  - name: ballast
    entrypoint: flows.monitor:monitor_structure
    work_pool: *pool
    triggers:
      - type: event
        enabled: true
        match:
          prefect.resource.id: prefect.flow-run.*
        match_related:
          prefect.resource.role: flow
          prefect.resource.name: process-campaign
        expect:
          - prefect.flow-run.Completed
        parameters:
          flow_run_id: "{{ event.resource.id }}"
