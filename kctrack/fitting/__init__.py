"""Fitting the body to keypoints: the start pose (``init``) and the subject's size (``scale``)."""
