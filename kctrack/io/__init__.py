"""File formats: keypoint detections (OpenPose JSON), keypoint maps (TOML), scaled URDFs."""
