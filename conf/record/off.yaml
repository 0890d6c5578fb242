mode: "off"
figures: true
