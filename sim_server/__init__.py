"""sim_server process package."""
