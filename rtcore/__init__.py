"""rtcore runtime: scheduler, pipeline, config, CLI, recording."""
