outputs:
  video_width: 1281
