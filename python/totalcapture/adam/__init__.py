"""Learning Adam from Frank's fits (METHOD.md section 4, docs/adam.md): studio captures of clothed
people, Frank fitted to each (keypoints + ICP), the per-vertex normal displacement onto the cloud,
un-posed to the rest pose; the identity PCA of the registered people; keypoint regressors learned
where the detectors put their keypoints."""
