# vsrun's primary config. Groups mirror the code's seams; `experiment=case1` presets only override.
# Every key is typed by vsrun/app/config.py (schema `vsrun_schema`, generated from the parameter classes: their
# fields are the keys, types and defaults); unknown keys and wrong types fail. The YAML only picks values.
defaults:
  - vsrun_schema
  - features: s_prime
  - scenario: free
  - controller: paper
  - gains: paper
  - fuzzy: "off"
  - estimator: mean
  - robot: lwr4
  - camera: default
  - target: rectangle
  - record: save
  - sim: default
  - sensing: oracle
  - _self_
  - optional experiment: null

# Top-level keys (vsrun/app/config.py:VsrunConfig): experiment_name (run), seed (0), planner (auto | hold | fuzzy |
# gradient; auto: fuzzy when fuzzy.enabled, else hold); task.ramp_s (vsrun/episode/spec.py:TaskParams).

hydra:
  run:
    # Microseconds in the name: two runs never share (and overwrite) a directory.
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}-${experiment_name}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}-${experiment_name}
    subdir: ${hydra.job.num}
  job:
    name: vsrun   # the job's log file is vsrun.log (Hydra would name it after the calling module)
    chdir: false
  callbacks:
    summary:
      _target_: vsrun.app.callbacks.SummaryCallback
