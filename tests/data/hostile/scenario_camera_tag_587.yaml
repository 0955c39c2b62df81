# expect: exit 2 camera.tag_id: expected an AprilTag 36h11 id
camera: {tag_id: 587}
