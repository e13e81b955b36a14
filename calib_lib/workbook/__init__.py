"""The workbook: run settings, run folder, metrics.json, notebook steps, pipeline, batch, CLI."""
