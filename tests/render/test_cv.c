/* test_cv.c - the OpenCV shim (render/kb_cv.h): images, pixels, drawing,
 * text, PNG files, H.264 video through FFmpeg, and every failure turned
 * into a status and a message. */
#define _XOPEN_SOURCE 700
#include "kb_test.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "kb_cv.h"
#include "kb_util.h"

static const kb_rgb black = {0, 0, 0}, white = {255, 255, 255}, red = {255, 0, 0};

static char tmp_dir[256];

static int setup_dir(void **state)
{
    (void)state;
    snprintf(tmp_dir, sizeof tmp_dir, "%s/test_cv.%ld", KB_BINARY_DIR, (long)getpid());
    kb_error err = {0};
    kb_remove_tree(tmp_dir, &err);
    return kb_mkdir_p(tmp_dir, &err);
}

static int teardown_dir(void **state)
{
    (void)state;
    kb_error err = {0};
    return kb_remove_tree(tmp_dir, &err);
}

/* Number of entries in dir whose name starts with prefix. */
static int count_entries(const char *dir, const char *prefix)
{
    DIR *d = opendir(dir);
    if (!d)
        return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (!strncmp(e->d_name, prefix, strlen(prefix)))
            n++;
    closedir(d);
    return n;
}

static void assert_rgb(kb_rgb got, kb_rgb want, int tol)
{
    if (abs(got.r - want.r) > tol || abs(got.g - want.g) > tol || abs(got.b - want.b) > tol) {
        print_error("pixel (%d, %d, %d), expected (%d, %d, %d) +- %d\n", got.r, got.g, got.b, want.r,
                    want.g, want.b, tol);
        fail();
    }
}

static void test_image_basics(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(40, 30, (kb_rgb){10, 20, 30}, &img, &err), &err);
    assert_int_equal(kb_cv_image_width(img), 40);
    assert_int_equal(kb_cv_image_height(img), 30);
    assert_rgb(kb_cv_image_pixel(img, 5, 5), (kb_rgb){10, 20, 30}, 0);
    /* stored BGR */
    uint8_t *row = kb_cv_image_row(img, 3);
    assert_int_equal(row[0], 30);
    assert_int_equal(row[2], 10);
    assert_null(kb_cv_image_row(img, 30));
    /* clamped access */
    assert_rgb(kb_cv_image_pixel(img, -5, 100), (kb_rgb){10, 20, 30}, 0);
    kb_cv_image_clear(img, red);
    assert_rgb(kb_cv_image_pixel(img, 39, 29), red, 0);

    /* RGBA, bottom-up rows flipped */
    uint8_t *rgba = calloc(40 * 30 * 4, 1);
    for (int x = 0; x < 40; x++) {
        uint8_t *p = rgba + 4 * x; /* first row in memory = bottom row of the image */
        p[0] = 1;
        p[1] = 2;
        p[2] = 3;
        p[3] = 255;
    }
    KB_ASSERT_OK(kb_cv_image_set_rgba(img, rgba, 1, &err), &err);
    assert_rgb(kb_cv_image_pixel(img, 7, 29), (kb_rgb){1, 2, 3}, 0);
    assert_rgb(kb_cv_image_pixel(img, 7, 0), black, 0);
    KB_ASSERT_OK(kb_cv_image_set_rgba(img, rgba, 0, &err), &err);
    assert_rgb(kb_cv_image_pixel(img, 7, 0), (kb_rgb){1, 2, 3}, 0);
    free(rgba);

    /* resize and blit */
    kb_cv_image *small = NULL;
    KB_ASSERT_OK(kb_cv_image_create(20, 15, white, &small, &err), &err);
    kb_cv_image_clear(img, (kb_rgb){100, 100, 100});
    KB_ASSERT_OK(kb_cv_image_resize(img, small, &err), &err);
    assert_rgb(kb_cv_image_pixel(small, 10, 7), (kb_rgb){100, 100, 100}, 0);
    kb_cv_image_clear(small, red);
    kb_cv_image_blit(small, img, 30, 25); /* clipped */
    assert_rgb(kb_cv_image_pixel(img, 35, 27), red, 0);
    assert_rgb(kb_cv_image_pixel(img, 29, 27), (kb_rgb){100, 100, 100}, 0);
    kb_cv_image_blit(small, img, -100, -100); /* fully outside: nothing */
    kb_cv_image_destroy(&small);
    kb_cv_image_destroy(&img);
    assert_null(img);
    kb_cv_image_destroy(&img); /* NULL-safe */
}

static void test_image_bad_sizes(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_cv_image *img = NULL;
    KB_ASSERT_STATUS(kb_cv_image_create(0, 10, black, &img, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "0x10");
    assert_null(img);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_cv_image_create(20000, 10, black, &img, &err), KB_EINPUT, &err);
}

static void test_drawing(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(100, 100, black, &img, &err), &err);
    /* filled rectangle covers exactly [x0, x1) x [y0, y1) */
    kb_cv_rect(img, 10, 20, 30, 40, red, 0);
    assert_rgb(kb_cv_image_pixel(img, 10, 20), red, 0);
    assert_rgb(kb_cv_image_pixel(img, 29, 39), red, 0);
    assert_rgb(kb_cv_image_pixel(img, 30, 39), black, 0);
    assert_rgb(kb_cv_image_pixel(img, 29, 40), black, 0);
    /* outlined rectangle: the border only */
    kb_cv_image_clear(img, black);
    kb_cv_rect(img, 10, 10, 90, 90, white, 2);
    assert_true(kb_cv_image_pixel(img, 10, 50).r > 100);
    assert_rgb(kb_cv_image_pixel(img, 50, 50), black, 0);
    /* line: anti-aliased, passes through its middle */
    kb_cv_image_clear(img, black);
    kb_cv_line(img, 0, 50, 99, 50, white, 3);
    assert_rgb(kb_cv_image_pixel(img, 50, 50), white, 10);
    assert_rgb(kb_cv_image_pixel(img, 50, 10), black, 0);
    /* filled circle */
    kb_cv_image_clear(img, black);
    kb_cv_circle(img, 50, 50, 20, red, 0);
    assert_rgb(kb_cv_image_pixel(img, 50, 50), red, 0);
    assert_rgb(kb_cv_image_pixel(img, 50, 75), black, 0);
    /* polygon at alpha 0.5 over black */
    kb_cv_image_clear(img, black);
    double tri[] = {10, 10, 90, 10, 50, 90};
    kb_cv_polygon_fill(img, tri, 3, white, 0.5);
    KB_ASSERT_RANGE(kb_cv_image_pixel(img, 50, 30).r, 120, 135);
    assert_rgb(kb_cv_image_pixel(img, 5, 80), black, 0);
    /* dashed polyline: some pixels on the line are drawn, some not */
    kb_cv_image_clear(img, black);
    double pl[] = {0, 20, 99, 20};
    kb_cv_polyline(img, pl, 2, white, 1, 5);
    int on = 0, off = 0;
    for (int x = 0; x < 100; x++)
        if (kb_cv_image_pixel(img, x, 20).r > 128)
            on++;
        else
            off++;
    KB_ASSERT_RANGE(on, 35, 65);
    KB_ASSERT_RANGE(off, 35, 65);
    kb_cv_image_destroy(&img);
}

/* A drawing call OpenCV refuses (a line 100000 px thick: OpenCV's limit is
 * 32767) is kept on the image: kb_cv_image_check names the call and
 * OpenCV's message, and the image is not written as a PNG or a video frame
 * (it would lack what the call should have drawn). Each void call reports
 * its own failure; the first one is kept. */
static void test_drawing_failures(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(64, 64, black, &img, &err), &err);
    kb_cv_line(img, 0, 0, 63, 63, white, 2);
    KB_ASSERT_OK(kb_cv_image_check(img, &err), &err);
    kb_cv_line(img, 0, 0, 63, 63, white, 100000);
    KB_ASSERT_STATUS(kb_cv_image_check(img, &err), KB_EFAIL, &err);
    KB_ASSERT_CONTAINS(err.message, "line: OpenCV");
    KB_ASSERT_CONTAINS(err.message, "thickness");
    kb_cv_circle(img, 10, 10, 5, white, 100000); /* a second failure: the first is kept */
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_cv_image_check(img, &err), KB_EFAIL, &err);
    KB_ASSERT_CONTAINS(err.message, "line: OpenCV");
    char path[320];
    snprintf(path, sizeof path, "%s/failed.png", tmp_dir);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_cv_image_write_png(img, path, &err), KB_EFAIL, &err);
    KB_ASSERT_CONTAINS(err.message, "failed.png");
    KB_ASSERT_CONTAINS(err.message, "line: OpenCV");
    assert_int_equal(kb_path_exists(path), 0);
    assert_int_equal(count_entries(tmp_dir, ".failed"), 0);
    char stem[300];
    snprintf(stem, sizeof stem, "%s/failed", tmp_dir);
    kb_cv_video *v = NULL;
    kb_cv_video_desc d = {64, 64, 25, 0};
    KB_ASSERT_OK(kb_cv_video_open(stem, &d, &v, &err), &err);
    KB_ASSERT_STATUS(kb_cv_video_write(v, img, &err), KB_EFAIL, &err);
    KB_ASSERT_CONTAINS(err.message, "line: OpenCV");
    kb_cv_video_abort(&v);
    kb_cv_image_destroy(&img);
    /* circle, rectangle and polyline report theirs the same way */
    const double xy[] = {1, 1, 30, 1, 30, 30};
    const char *want[3] = {"circle: OpenCV", "rectangle: OpenCV", "polyline: OpenCV"};
    for (int k = 0; k < 3; k++) {
        KB_ASSERT_OK(kb_cv_image_create(64, 64, black, &img, &err), &err);
        if (k == 0)
            kb_cv_circle(img, 10, 10, 5, white, 100000);
        else if (k == 1)
            kb_cv_rect(img, 1, 1, 30, 30, white, 100000);
        else
            kb_cv_polyline(img, xy, 3, white, 100000, 0);
        KB_ASSERT_STATUS(kb_cv_image_check(img, &err), KB_EFAIL, &err);
        KB_ASSERT_CONTAINS(err.message, want[k]);
        kb_error_clear(&err);
        kb_cv_image_destroy(&img);
    }
}

/* The ink's bounding box (pixels brighter than 128 on black). */
static void ink_box(kb_cv_image *img, int *x0, int *y0, int *x1, int *y1)
{
    *x0 = *y0 = 1 << 30;
    *x1 = *y1 = -1;
    for (int y = 0; y < kb_cv_image_height(img); y++)
        for (int x = 0; x < kb_cv_image_width(img); x++)
            if (kb_cv_image_pixel(img, x, y).g > 128) {
                if (x < *x0)
                    *x0 = x;
                if (x > *x1)
                    *x1 = x;
                if (y < *y0)
                    *y0 = y;
                if (y > *y1)
                    *y1 = y;
            }
}

static void test_text(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_cv_font *font = NULL;
    KB_ASSERT_OK(kb_cv_font_open(NULL, &font, &err), &err);
    int w, a, d;
    KB_ASSERT_OK(kb_cv_text_size(font, "Hgy 12", 40, &w, &a, &d, &err), &err);
    KB_ASSERT_RANGE(w, 80, 160);
    KB_ASSERT_RANGE(a, 20, 40);
    KB_ASSERT_RANGE(d, 4, 15);
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(400, 200, black, &img, &err), &err);
    int x0, y0, x1, y1;
    /* left baseline: ink starts at x, capitals end at the baseline */
    KB_ASSERT_OK(kb_cv_text(img, font, "HH", 100, 100, 40, white, KB_CV_LEFT_BASELINE, 0, &err), &err);
    ink_box(img, &x0, &y0, &x1, &y1);
    KB_ASSERT_RANGE(x0, 100, 106);
    KB_ASSERT_RANGE(y1, 97, 100);
    KB_ASSERT_RANGE(100 - y0, 24, 32);
    /* centre-middle: the box centred on the point */
    kb_cv_image_clear(img, black);
    KB_ASSERT_OK(kb_cv_text(img, font, "HHHH", 200, 100, 40, white, KB_CV_CENTER_MIDDLE, 0, &err), &err);
    ink_box(img, &x0, &y0, &x1, &y1);
    KB_ASSERT_NEAR(0.5 * (x0 + x1), 200, 4);
    KB_ASSERT_RANGE(y0, 75, 100);
    /* rotated: taller than wide, right-top anchored inside the point */
    kb_cv_image_clear(img, black);
    KB_ASSERT_OK(kb_cv_text(img, font, "HHHHHH", 300, 20, 30, white, KB_CV_RIGHT_TOP, 1, &err), &err);
    ink_box(img, &x0, &y0, &x1, &y1);
    assert_true(y1 - y0 > 2 * (x1 - x0));
    KB_ASSERT_RANGE(x1, 280, 301);
    KB_ASSERT_RANGE(y0, 18, 26);
    /* UTF-8 and an empty string */
    KB_ASSERT_OK(kb_cv_text(img, font, "45\xc2\xb0 mm\xc2\xb2", 10, 150, 20, white, KB_CV_LEFT_BASELINE, 0, &err), &err);
    KB_ASSERT_OK(kb_cv_text(img, font, "", 10, 150, 20, white, KB_CV_LEFT_BASELINE, 0, &err), &err);
    KB_ASSERT_STATUS(kb_cv_text(img, font, "x", 10, 150, 0, white, KB_CV_LEFT_BASELINE, 0, &err), KB_EINPUT, &err);
    kb_cv_image_destroy(&img);
    kb_cv_font_destroy(&font);
    assert_null(font);
}

static void test_missing_font(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_cv_font *font = NULL;
    KB_ASSERT_STATUS(kb_cv_font_open("/no/such/font.ttf", &font, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "/no/such/font.ttf");
    assert_null(font);
    /* a file that is not a font */
    char path[300];
    snprintf(path, sizeof path, "%s/not_a_font.ttf", tmp_dir);
    KB_ASSERT_OK(kb_write_file(path, "hello", 5, &err), &err);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_cv_font_open(path, &font, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "not_a_font.ttf");
    assert_null(font);
}

static void test_png_round_trip(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_cv_image *img = NULL, *back = NULL;
    KB_ASSERT_OK(kb_cv_image_create(64, 48, (kb_rgb){1, 2, 3}, &img, &err), &err);
    kb_cv_rect(img, 10, 10, 20, 20, (kb_rgb){200, 100, 50}, 0);
    char path[300];
    snprintf(path, sizeof path, "%s/round.png", tmp_dir);
    KB_ASSERT_OK(kb_cv_image_write_png(img, path, &err), &err);
    assert_int_equal(count_entries(tmp_dir, ".round"), 0); /* no temporary left */
    KB_ASSERT_OK(kb_cv_image_read(path, &back, &err), &err);
    assert_int_equal(kb_cv_image_width(back), 64);
    assert_rgb(kb_cv_image_pixel(back, 15, 15), (kb_rgb){200, 100, 50}, 0);
    assert_rgb(kb_cv_image_pixel(back, 40, 40), (kb_rgb){1, 2, 3}, 0);
    kb_cv_image_destroy(&back);
    /* unwritable directory, unreadable file */
    KB_ASSERT_STATUS(kb_cv_image_write_png(img, "/no/such/dir/x.png", &err), KB_EFAIL, &err);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_cv_image_read("/no/such/file.png", &back, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "/no/such/file.png");
    snprintf(path, sizeof path, "%s/garbage.png", tmp_dir);
    KB_ASSERT_OK(kb_write_file(path, "not a png", 9, &err), &err);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_cv_image_read(path, &back, &err), KB_EINPUT, &err);
    kb_cv_image_destroy(&img);
}

/* ffprobe's codec, size and frame count of a video. */
static int probe(const char *path, char *codec, int *w, int *h, int *frames)
{
    char cmd[600];
    snprintf(cmd, sizeof cmd,
             "ffprobe -v error -count_frames -select_streams v:0 -show_entries "
             "stream=codec_name,width,height,nb_read_frames -of csv=p=0 '%s'",
             path);
    FILE *p = popen(cmd, "r");
    if (!p)
        return -1;
    char line[256] = "";
    char *got = fgets(line, sizeof line, p);
    int st = pclose(p);
    if (!got || st != 0)
        return -1;
    char *c = strtok(line, ",");
    snprintf(codec, 16, "%s", c ? c : "");
    *w = atoi(strtok(NULL, ","));
    *h = atoi(strtok(NULL, ","));
    *frames = atoi(strtok(NULL, ","));
    return 0;
}

static void test_video(void **state)
{
    (void)state;
    kb_error err = {0};
    char stem[300];
    snprintf(stem, sizeof stem, "%s/clip", tmp_dir);
    kb_cv_video *v = NULL;
    kb_cv_video_desc d = {320, 240, 25, 0};
    KB_ASSERT_OK(kb_cv_video_open(stem, &d, &v, &err), &err);
    assert_string_equal(kb_cv_video_codec(v), "h264");
    char final[320];
    snprintf(final, sizeof final, "%s.mp4", stem);
    assert_string_equal(kb_cv_video_path(v), final);
    kb_cv_image *frame = NULL;
    KB_ASSERT_OK(kb_cv_image_create(320, 240, black, &frame, &err), &err);
    for (int i = 0; i < 12; i++) {
        kb_cv_image_clear(frame, black);
        kb_cv_circle(frame, 20 + 20 * i, 120, 15, red, 0);
        KB_ASSERT_OK(kb_cv_video_write(v, frame, &err), &err);
    }
    /* nothing under the final name until close */
    assert_int_equal(kb_path_exists(final), 0);
    /* a frame of the wrong size is refused */
    kb_cv_image *wrong = NULL;
    KB_ASSERT_OK(kb_cv_image_create(100, 100, black, &wrong, &err), &err);
    KB_ASSERT_STATUS(kb_cv_video_write(v, wrong, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "100x100");
    kb_error_clear(&err);
    KB_ASSERT_OK(kb_cv_video_close(&v, &err), &err);
    assert_null(v);
    char codec[16];
    int w = 0, h = 0, n = 0;
    assert_int_equal(probe(final, codec, &w, &h, &n), 0);
    assert_string_equal(codec, "h264");
    assert_int_equal(w, 320);
    assert_int_equal(h, 240);
    assert_int_equal(n, 12);
    assert_int_equal(count_entries(tmp_dir, ".clip"), 0);

    /* the same through OpenCV's own writer (KB_VIDEO_ENCODER=opencv; the
     * default is the ffmpeg program when it is installed) */
    setenv("KB_VIDEO_ENCODER", "opencv", 1);
    snprintf(stem, sizeof stem, "%s/clip_cv", tmp_dir);
    KB_ASSERT_OK(kb_cv_video_open(stem, &d, &v, &err), &err);
    for (int i = 0; i < 7; i++)
        KB_ASSERT_OK(kb_cv_video_write(v, frame, &err), &err);
    KB_ASSERT_OK(kb_cv_video_close(&v, &err), &err);
    unsetenv("KB_VIDEO_ENCODER");
    snprintf(final, sizeof final, "%s.mp4", stem);
    assert_int_equal(probe(final, codec, &w, &h, &n), 0);
    assert_string_equal(codec, "h264");
    assert_int_equal(n, 7);
    assert_int_equal(count_entries(tmp_dir, ".clip"), 0);

    /* aborted: no file at all */
    snprintf(stem, sizeof stem, "%s/aborted", tmp_dir);
    KB_ASSERT_OK(kb_cv_video_open(stem, &d, &v, &err), &err);
    KB_ASSERT_OK(kb_cv_video_write(v, frame, &err), &err);
    kb_cv_video_abort(&v);
    assert_null(v);
    assert_int_equal(count_entries(tmp_dir, "aborted"), 0);
    assert_int_equal(count_entries(tmp_dir, ".aborted"), 0);
    kb_cv_video_abort(&v); /* NULL-safe */

    /* closed without frames: an error and no file */
    KB_ASSERT_OK(kb_cv_video_open(stem, &d, &v, &err), &err);
    KB_ASSERT_STATUS(kb_cv_video_close(&v, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "no frames");
    assert_int_equal(count_entries(tmp_dir, "aborted"), 0);
    assert_int_equal(count_entries(tmp_dir, ".aborted"), 0);

    /* bad sizes and directories */
    kb_error_clear(&err);
    kb_cv_video_desc odd = {321, 240, 25, 0};
    KB_ASSERT_STATUS(kb_cv_video_open(stem, &odd, &v, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "321x240");
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_cv_video_open("/no/such/dir/clip", &d, &v, &err), KB_EFAIL, &err);
    KB_ASSERT_CONTAINS(err.message, "/no/such/dir/clip");
    assert_null(v);
    kb_cv_image_destroy(&wrong);
    kb_cv_image_destroy(&frame);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_image_basics),
        cmocka_unit_test(test_image_bad_sizes),
        cmocka_unit_test(test_drawing),
        cmocka_unit_test(test_drawing_failures),
        cmocka_unit_test(test_text),
        cmocka_unit_test(test_missing_font),
        cmocka_unit_test(test_png_round_trip),
        cmocka_unit_test(test_video),
    };
    return cmocka_run_group_tests(tests, setup_dir, teardown_dir);
}
