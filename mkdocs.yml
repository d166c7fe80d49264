site_name: rasec-opt
docs_dir: docs
nav:
  - Home: index.md
  - Results: results.md
  - Solvers: solvers.md
  - Problem and preset files: formats.md
  - JSON outputs: json.md
  - Real sensor readings: sensors.md
  - Guarantees: guarantees.md
  - Speed: speed.md
  - API reference: api.md
