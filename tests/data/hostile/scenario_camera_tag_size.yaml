# expect: exit 2 camera.tag_size_m: expected a positive number
camera: {tag_size_m: -0.08}
