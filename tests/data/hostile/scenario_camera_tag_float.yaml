# expect: exit 2 scenario.camera.tag_id: expected a whole number, got 1.5
camera: {tag_id: 1.5}
