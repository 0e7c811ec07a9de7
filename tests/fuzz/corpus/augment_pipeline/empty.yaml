view_augmentations: []
