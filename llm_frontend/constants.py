"""The front end's special tokens: re-exported from `graspopt.tokens`, where the dataset's
conversations (which write them) keep the one definition."""

from graspopt.tokens import (GRASP_PLACEHOLDER, IGNORE_INDEX, NUM_BINS, POINT_CLOUD_TOKEN,  # noqa: F401
                             bin_token, hand_token)
