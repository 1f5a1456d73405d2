/* Writes the fuzz seed corpus from protocol/vectors: each frame's bytes (frame dir) and type + payload (msg dir). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL;
    long n;
    if (f == NULL || fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        if (f != NULL) {
            fclose(f);
        }
        return NULL;
    }
    buf = malloc((size_t)n + 1);
    if (buf != NULL && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    if (buf != NULL) {
        buf[n] = '\0';
    }
    fclose(f);
    return buf;
}

/* Writes prefix (if >= 0) then the bytes of hex to dir/name; returns 0 on success. */
static int write_hex(const char *dir, const char *name, int prefix, const char *hex)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    if (f == NULL) {
        return 1;
    }
    if (prefix >= 0) {
        fputc(prefix, f);
    }
    for (size_t i = 0; hex[i] != '\0' && hex[i + 1] != '\0'; i += 2) {
        unsigned v = 0;
        if (sscanf(hex + i, "%2x", &v) != 1) {
            fclose(f);
            return 1;
        }
        fputc((int)v, f);
    }
    return fclose(f) != 0;
}

static int convert(const char *vectors_dir, const char *file, const char *frame_dir, const char *msg_dir)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", vectors_dir, file);
    char *text = slurp(path);
    cJSON *doc = text != NULL ? cJSON_Parse(text) : NULL;
    free(text);
    const cJSON *v;
    int count = 0;
    if (doc == NULL) {
        fprintf(stderr, "vectors_to_corpus: cannot read %s\n", path);
        return -1;
    }
    cJSON_ArrayForEach(v, cJSON_GetObjectItemCaseSensitive(doc, "vectors"))
    {
        const cJSON *name = cJSON_GetObjectItemCaseSensitive(v, "name");
        const cJSON *hex = cJSON_GetObjectItemCaseSensitive(v, "hex");
        const cJSON *payload = cJSON_GetObjectItemCaseSensitive(v, "payload_hex");
        const cJSON *type = cJSON_GetObjectItemCaseSensitive(v, "type_id");
        if (!cJSON_IsString(name) || !cJSON_IsString(hex) || write_hex(frame_dir, name->valuestring, -1, hex->valuestring)) {
            cJSON_Delete(doc);
            return -1;
        }
        if (cJSON_IsString(payload) && cJSON_IsNumber(type) &&
            write_hex(msg_dir, name->valuestring, type->valueint, payload->valuestring)) {
            cJSON_Delete(doc);
            return -1;
        }
        count++;
    }
    cJSON_Delete(doc);
    return count;
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: vectors_to_corpus VECTORS_DIR FRAME_CORPUS_DIR MSG_CORPUS_DIR\n");
        return 2;
    }
    int a = convert(argv[1], "valid.json", argv[2], argv[3]);
    int b = convert(argv[1], "malformed.json", argv[2], argv[3]);
    if (a < 0 || b < 0) {
        return 1;
    }
    printf("vectors_to_corpus: %d valid and %d malformed seeds\n", a, b);
    return 0;
}
