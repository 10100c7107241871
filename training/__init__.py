"""Training, evaluation and reproduction scripts of fracdamp_env (run as ``python -m training.NAME``)."""
