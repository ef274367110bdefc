# FuncGrasp DAG. Each stage: stages/<name>.py, `funcgrasp <name>`, params.yaml section <name>,
# outputs under artifacts/<name>/. Keep the DAG table in README.md true.
stages: {}
