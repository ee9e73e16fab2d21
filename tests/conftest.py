import os

os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")
