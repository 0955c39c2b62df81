# expect: exit 2 servo.law: expected one of
servo: {law: magic}
