"""controller process package."""
