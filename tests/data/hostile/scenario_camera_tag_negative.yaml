# expect: exit 2 camera.tag_id: expected an AprilTag 36h11 id, 0 to 586, got -1
camera: {mode: rendered, tag_id: -1}
