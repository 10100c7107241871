"""Training, evaluation and reproduction scripts of fracdamp_env (run as ``python -m training.NAME``).

The package needs the ``train`` extra (``pip install 'fracdamp_env[train]'``); without it, importing it says so.
"""

from fracdamp_env.util.extras import require_extra

require_extra("train", "the training package (python -m training.*)")
