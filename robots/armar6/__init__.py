"""ARMAR-6's data (limits, fitted capsules) and the script that fits the capsules (`fit_capsules`)."""
